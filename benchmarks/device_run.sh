#!/usr/bin/env bash
# benchmarks/device_run.sh: the issue-26 measurements on a machine with a GPU, in one script that fits in 8 minutes.
#
#     OUT=DIR bash benchmarks/device_run.sh        # from the repository root; PYTHON=... picks the interpreter
#
# 1. The GL renderer: passkit's own context (EGL through moderngl) must be the accelerator's. The script
#    tries EGL as configured, then each glvnd vendor file other than Mesa's (NVIDIA's, named by
#    __EGL_VENDOR_LIBRARY_FILENAMES), and keeps the first whose GL_RENDERER is not a software rasteriser
#    (llvmpipe, softpipe, swrast). When none is, it writes $OUT/renderer.json, prints one line
#    "device_run: no accelerator: ..." naming the renderer, and exits 0 (nothing else is measured).
# 2. With the accelerator: `passkit bench` static and --animated on the iPhone test scene under iphone4s
#    and desktop, lights_300 under iphone4s, the many-mesh 2M-triangle stage (many_mesh_bench.py) and
#    the pyrender peer, each bounded by `timeout`, each writing JSON under $OUT; $OUT/summary.json lists
#    every step with its exit status and seconds. A step that fails is recorded and the next one runs.
set -u
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
OUT="${OUT:-$ROOT/benchmarks/results/device}"
PYTHON="${PYTHON:-python3}"
mkdir -p "$OUT"
START=$(date +%s)
BUDGET_S=${BUDGET_S:-470}  # 8 minutes less the renderer check's margin

SCENE=stages/iphone_demo.usda  # the test scene of "Light Pre Pass Renderer on iPhone"

if ! "$PYTHON" -c "import passkit, moderngl" 2>/dev/null; then
    echo "device_run: passkit cannot be imported by $PYTHON (install it: pip install -e .); nothing measured"
    exit 1
fi

# --- 1. the renderer -------------------------------------------------------------------------------
probe() {  # prints GL_RENDERER of a context made as passkit's Device makes its own (EGL, GL 3.3), under the current environment
    "$PYTHON" -c 'import moderngl; print(moderngl.create_standalone_context(backend="egl", require=330).info["GL_RENDERER"])' 2>/dev/null
}
software() { case "$1" in *llvmpipe*|*softpipe*|*swrast*|*"Software Rasterizer"*|"") return 0 ;; *) return 1 ;; esac; }

RENDERER="$(probe | tail -n 1)"
VENDOR_FILE="${__EGL_VENDOR_LIBRARY_FILENAMES:-}"
if software "$RENDERER"; then
    for f in /usr/share/glvnd/egl_vendor.d/*.json /etc/glvnd/egl_vendor.d/*.json; do
        [ -e "$f" ] || continue
        case "$f" in *mesa*) continue ;; esac
        candidate="$(__EGL_VENDOR_LIBRARY_FILENAMES="$f" probe | tail -n 1)"
        if ! software "$candidate"; then RENDERER="$candidate"; VENDOR_FILE="$f"; break; fi
    done
fi
"$PYTHON" - "$OUT/renderer.json" "$RENDERER" "$VENDOR_FILE" <<'EOF'
import json, sys
out, renderer, vendor = sys.argv[1:4]
json.dump({"gl_renderer": renderer, "egl_vendor_file": vendor or None}, open(out, "w"), indent=2)
EOF
if software "$RENDERER" && [ -z "${DEVICE_RUN_FORCE:-}" ]; then  # DEVICE_RUN_FORCE=1: measure anyway (to try the script here)
    echo "device_run: no accelerator: passkit's GL renderer is '${RENDERER:-none}' (a software rasteriser; glvnd EGL vendors present: $(ls /usr/share/glvnd/egl_vendor.d/ 2>/dev/null | tr '\n' ' ')); nothing measured"
    exit 0
fi
[ -n "$VENDOR_FILE" ] && export __EGL_VENDOR_LIBRARY_FILENAMES="$VENDOR_FILE"
echo "device_run: GL renderer '$RENDERER'"

# --- 2. the measurements ---------------------------------------------------------------------------
STEPS=()
step() {  # step NAME LIMIT_S COMMAND...: run with a timeout within what is left of the budget
    local name=$1 limit=$2; shift 2
    local left=$((BUDGET_S - ($(date +%s) - START)))
    if [ "$left" -lt 10 ]; then STEPS+=("$name skipped 0"); echo "device_run: $name skipped (budget spent)"; return; fi
    [ "$limit" -gt "$left" ] && limit=$left
    local t0=$(date +%s)
    timeout "$limit" "$@" > "$OUT/$name.log" 2>&1
    local rc=$?
    STEPS+=("$name $rc $(($(date +%s) - t0))")
    echo "device_run: $name rc $rc in $(($(date +%s) - t0)) s"
}
BENCH=("$PYTHON" -m passkit bench)
step demo_iphone4s_static 60 "${BENCH[@]}" "$SCENE" --profile iphone4s --frames 200 --json "$OUT/demo_iphone4s_static.json"
step demo_iphone4s_animated 60 "${BENCH[@]}" "$SCENE" --profile iphone4s --animated --json "$OUT/demo_iphone4s_animated.json"
step demo_desktop_static 60 "${BENCH[@]}" "$SCENE" --profile desktop --frames 200 --json "$OUT/demo_desktop_static.json"
step demo_desktop_animated 60 "${BENCH[@]}" "$SCENE" --profile desktop --animated --json "$OUT/demo_desktop_animated.json"
step lights_300 60 "${BENCH[@]}" stages/lights_300.usda --profile iphone4s --frames 100 --json "$OUT/lights_300.json"
step many_meshes 150 "$PYTHON" benchmarks/many_mesh_bench.py --frames 20 --out "$OUT"
step peer_pyrender 90 "$PYTHON" benchmarks/peer_pyrender.py --stage "$SCENE" --json "$OUT/peer_pyrender.json"

"$PYTHON" - "$OUT/summary.json" "$RENDERER" "${STEPS[@]}" <<'EOF'
import json, sys
out, renderer, *steps = sys.argv[1:]
rows = [dict(zip(("step", "rc", "seconds"), s.split())) for s in steps]
json.dump({"gl_renderer": renderer, "steps": [{"step": r["step"], "rc": r["rc"] if r["rc"] == "skipped" else int(r["rc"]), "seconds": int(r["seconds"])} for r in rows]}, open(out, "w"), indent=2)
EOF
echo "device_run: results in $OUT"
