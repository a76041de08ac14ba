// passkit view: the page. It shows the frames passkit renders on the server and sends the changes the user makes
// as JSON messages over one WebSocket (protocol: passkit/view/server.py and state.py; docs/view.md).
"use strict";
(() => {
  const $ = (id) => document.getElementById(id);
  const canvas = $("frame");
  const paint = canvas.getContext("2d");
  const ORBIT_DEGREES_PER_PIXEL = 0.5;
  const ZOOM_PER_WHEEL_UNIT = 0.0015;
  const FPS_WINDOW_MS = 2000;

  let ws = null;
  let hello = null;
  let state = null;
  let config = { settings: [], aovs: [], passes: [] };
  let drag = null;          // {x, y, pan, orbit}: the pointer drag in progress
  let playing = false;
  let lastArrival = 0;      // ms (performance.now) of the last frame, for play's clock
  let arrivals = [];        // arrival times of recent frames, for the frame rate
  let errorSeq = null;      // the request a render refusal answered; a later frame clears it
  let settingKeys = "";     // the keys the settings panel was built for

  // A state as canonical JSON (sorted keys): #frame's data-state is the state the frame shows, data-wanted the
  // state this page asked for last; equal, the frame is up to date (what scripts and tests wait for).
  function canonical(value) {
    if (Array.isArray(value)) return `[${value.map(canonical).join(",")}]`;
    if (value && typeof value === "object") {
      return `{${Object.keys(value).sort().map((k) => `${JSON.stringify(k)}:${canonical(value[k])}`).join(",")}}`;
    }
    return JSON.stringify(value);
  }

  function send(message) {
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(message));
    canvas.dataset.wanted = canonical(state);
  }

  function options(select, items, value) {
    select.replaceChildren(...items.map(([v, label]) => new Option(label, v)));
    select.value = value;
  }

  function showError(message, refused) {
    const box = $("error");
    box.textContent = message;
    box.hidden = false;
    canvas.classList.toggle("refused", refused);
  }

  function clearError() {
    $("error").hidden = true;
    $("error").textContent = "";
    canvas.classList.remove("refused");
    errorSeq = null;
  }

  // -- the frame ---------------------------------------------------------------------------------
  function fit() {
    const box = $("viewport");
    const room = Math.min(box.clientWidth / canvas.width, box.clientHeight / canvas.height);
    const scale = room >= 1 ? Math.floor(room) : room;  // whole multiples keep the pixels crisp
    canvas.style.width = `${canvas.width * scale}px`;
    canvas.style.height = `${canvas.height * scale}px`;
  }

  function onFrame(buffer) {
    const length = new DataView(buffer).getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, length)));
    const pixels = new Uint8ClampedArray(buffer, 4 + length, header.width * header.height * 4);
    if (canvas.width !== header.width || canvas.height !== header.height) {
      canvas.width = header.width;
      canvas.height = header.height;
      fit();
    }
    paint.putImageData(new ImageData(pixels, header.width, header.height), 0, 0);
    if (errorSeq === null || header.seq >= errorSeq) clearError();
    const now = performance.now();
    arrivals = arrivals.filter((t) => now - t < FPS_WINDOW_MS).concat([now]);
    const span = (arrivals[arrivals.length - 1] - arrivals[0]) / 1000;
    $("fps").textContent = arrivals.length > 1 && span > 0 ? `${((arrivals.length - 1) / span).toFixed(1)} fps` : "";
    $("frame-info").textContent = `${header.width}x${header.height}${header.aov ? ` ${header.aov}` : ""}, ` +
      `rendered in ${header.render_ms.toFixed(0)} ms (GPU frame ${header.frame_ms.toFixed(1)} ms, ${header.timing} timing)` +
      (header.dropped ? `, ${header.dropped} stale requests dropped` : "");
    showPasses(header.passes, header.frame_ms);
    canvas.dataset.seq = String(header.seq);
    canvas.dataset.state = canonical(header.state);
    canvas.dataset.frames = String(Number(canvas.dataset.frames) + 1);
    if (playing) advance(now);
    lastArrival = now;
  }

  function showPasses(timed, frameMs) {
    const ms = new Map(timed);
    const names = timed.length ? timed.map(([name]) => name) : config.passes;
    const longest = Math.max(1e-6, ...timed.map(([, v]) => v));
    $("passes").replaceChildren(...names.map((name) => {
      const li = document.createElement("li");
      li.dataset.pass = name;
      const label = document.createElement("span");
      label.className = "name";
      label.textContent = label.title = name;
      const bar = document.createElement("span");
      bar.className = "bar";
      bar.style.width = ms.has(name) ? `${(100 * ms.get(name)) / longest}%` : "0";
      const value = document.createElement("span");
      value.className = "ms";
      value.textContent = ms.has(name) ? `${ms.get(name).toFixed(2)} ms` : "";
      li.append(label, bar, value);
      return li;
    }));
    $("frame-ms").textContent = frameMs === undefined ? "" : `${frameMs.toFixed(1)} ms`;
  }

  // -- the free camera -----------------------------------------------------------------------------
  function orbitTo(orbit) {
    state.orbit = orbit;
    state.camera = "";
    $("camera").value = "";
    send({ camera: "", orbit });
  }

  canvas.addEventListener("pointerdown", (e) => {
    if (!state) return;
    drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey, orbit: { ...state.orbit, pan: [...state.orbit.pan] } };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    const o = { ...drag.orbit, pan: [...drag.orbit.pan] };
    if (drag.pan) {
      const radiiPerPixel = (2 * o.distance) / canvas.clientHeight;  // the framing view is about two radii high
      o.pan = [o.pan[0] - dx * radiiPerPixel, o.pan[1] + dy * radiiPerPixel];
    } else {
      o.azimuth = (((o.azimuth - dx * ORBIT_DEGREES_PER_PIXEL) % 360) + 360) % 360;
      o.elevation = Math.max(-89, Math.min(89, o.elevation + dy * ORBIT_DEGREES_PER_PIXEL));
    }
    orbitTo(o);
  });
  const endDrag = () => { drag = null; };
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    if (!state) return;
    orbitTo({ ...state.orbit, distance: Math.max(0.02, Math.min(50, state.orbit.distance * Math.exp(e.deltaY * ZOOM_PER_WHEEL_UNIT))) });
  }, { passive: false });
  $("reset-view").addEventListener("click", () => hello && orbitTo({ ...hello.default_orbit }));

  // -- time -------------------------------------------------------------------------------------------
  function showTime() {
    const range = hello.time_range;
    $("time").disabled = $("play").disabled = !range;
    if (!range) {
      $("time-label").textContent = "no time range: the default time";
      return;
    }
    $("time").min = String(range[0]);
    $("time").max = String(range[1]);
    $("time").value = String(state.time);
    $("time-label").textContent = `${Number(state.time).toFixed(1)} (${range[0]} to ${range[1]})`;
  }

  function setTime(t) {
    state.time = t;
    showTime();
    send({ time: t });
  }

  function advance(now) {  // playing: the next time code by the wall clock, as soon as a frame arrives
    const [start, end] = hello.time_range;
    let t = Number(state.time) + ((now - lastArrival) / 1000) * hello.time_codes_per_second;
    if (t > end) t = start + ((t - start) % (end - start || 1));
    setTime(t);
  }

  $("play").addEventListener("click", () => {
    playing = !playing;
    $("play").textContent = playing ? "pause" : "play";
    if (playing) {
      lastArrival = performance.now();
      advance(lastArrival + 1000 / hello.time_codes_per_second);
    }
  });
  $("time").addEventListener("input", () => setTime(Number($("time").value)));

  // -- menus --------------------------------------------------------------------------------------------
  for (const id of ["profile", "pipeline", "aov", "camera"]) {
    $(id).addEventListener("change", () => {
      state[id] = $(id).value;
      if (id === "profile" || id === "pipeline") {  // as the server does: another pipeline or profile may not have the AOV
        state.aov = "";
        $("aov").value = "";
      }
      send({ [id]: $(id).value });
    });
  }

  function showMenus() {
    options($("profile"), hello.profiles.map((p) => [p, p]), state.profile);
    options($("pipeline"), hello.pipelines.map((p) => [p, p]), state.pipeline);
    options($("aov"), [["", "back buffer"], ...config.aovs.map((a) => [a, a])], state.aov);
    options($("camera"), [["", "free camera (drag to orbit)"], ...hello.cameras.map((c) => [c, c])], state.camera);
  }

  // -- settings --------------------------------------------------------------------------------------------
  function setSetting(key, value) {
    state.settings[key] = value;
    send({ settings: { [key]: value } });
  }

  function settingInput(row) {
    let input;
    if (row.kind === "bool") {
      input = document.createElement("input");
      input.type = "checkbox";
      input.addEventListener("change", () => setSetting(row.key, input.checked));
    } else if (row.choices) {
      input = document.createElement("select");
      input.replaceChildren(...row.choices.map((c, i) => new Option(String(c), String(i))));
      input.addEventListener("change", () => setSetting(row.key, row.choices[Number(input.value)]));
    } else if ((row.kind === "int" || row.kind === "float") && row.minimum !== null && row.maximum !== null) {
      input = document.createElement("input");
      input.type = "range";
      input.min = String(row.minimum);
      input.max = String(row.maximum);
      input.step = row.kind === "int" ? "1" : String((row.maximum - row.minimum) / 1000);
      input.addEventListener("input", () => setSetting(row.key, Number(input.value)));
    } else if (row.kind === "int" || row.kind === "float") {
      input = document.createElement("input");
      input.type = "number";
      input.step = row.kind === "int" ? "1" : "any";
      if (row.minimum !== null) input.min = String(row.minimum);
      if (row.maximum !== null) input.max = String(row.maximum);
      input.addEventListener("change", () => {
        const v = Number(input.value);
        if (input.value !== "" && Number.isFinite(v)) setSetting(row.key, v);
      });
    } else {
      input = document.createElement("input");
      input.type = "text";
      input.addEventListener("change", () => setSetting(row.key, input.value));
    }
    input.dataset.setting = row.key;
    input.id = `setting-${row.key}`;
    return input;
  }

  function showValue(row, element) {
    const input = element.querySelector("[data-setting]");
    element.classList.toggle("overridden", row.key in state.settings);
    if (input === document.activeElement && input.type === "range") return;  // the user is moving it
    if (input.type === "checkbox") input.checked = Boolean(row.value);
    else if (input.tagName === "SELECT") input.value = String(row.choices.findIndex((c) => c === row.value));
    else input.value = String(row.value);
    const out = element.querySelector("output");
    if (out) out.textContent = row.kind === "int" ? String(row.value) : Number(row.value).toPrecision(3);
  }

  function showSettings() {
    const rows = config.settings;
    const panel = $("settings");
    const keys = rows.map((r) => r.key).join();
    if (keys !== settingKeys) {
      settingKeys = keys;
      const groups = new Map();
      for (const row of rows) {
        if (!groups.has(row.owner)) {
          const set = document.createElement("fieldset");
          const legend = document.createElement("legend");
          legend.textContent = row.owner;
          set.append(legend);
          groups.set(row.owner, set);
        }
        const line = document.createElement("div");
        line.className = "setting";
        line.dataset.row = row.key;
        const label = document.createElement("label");
        label.htmlFor = `setting-${row.key}`;
        label.textContent = row.key;
        const range = row.choices ? `one of ${row.choices.join(", ")}` :
          row.minimum !== null || row.maximum !== null ? `range [${row.minimum ?? "-inf"}, ${row.maximum ?? "inf"}]` : "";
        label.title = `${row.doc}\n(${row.kind}, default ${row.default}${range ? `, ${range}` : ""})`;
        const input = settingInput(row);
        let control = input;
        if (input.type === "range") {
          control = document.createElement("span");
          control.className = "slider";
          control.append(input, document.createElement("output"));
        }
        const reset = document.createElement("button");
        reset.type = "button";
        reset.className = "reset";
        reset.textContent = "\u00d7";
        reset.title = "back to the value of the stage, profile or pipeline";
        reset.addEventListener("click", () => {
          delete state.settings[row.key];
          send({ settings: { [row.key]: null } });
        });
        line.append(label, control, reset);
        groups.get(row.owner).append(line);
      }
      panel.replaceChildren(...groups.values());
    }
    for (const row of rows) showValue(row, panel.querySelector(`[data-row="${CSS.escape(row.key)}"]`));
  }

  // -- messages ----------------------------------------------------------------------------------------------
  function onText(message) {
    if (message.type === "hello") {
      hello = message;
      state = message.state;
      canvas.dataset.wanted = canonical(state);
      config = message.config;
      $("scene").textContent = message.scene;
      document.title = `passkit view: ${message.scene}`;
      showMenus();
      showSettings();
      showTime();
      showPasses([], undefined);
    } else if (message.type === "state") {
      const orbit = drag ? state.orbit : message.state.orbit;  // a drag in progress keeps its own camera
      state = { ...message.state, orbit };
      if (!drag) canvas.dataset.wanted = canonical(state);
      showMenus();
      showTime();
      showSettings();
    } else if (message.type === "config") {
      config = message;
      showMenus();
      showSettings();
      showPasses([], undefined);
    } else if (message.type === "error") {
      if (message.seq >= 0) errorSeq = message.seq + 1;  // a render refusal: until a later request's frame
      showError(message.message, message.seq >= 0);
      if (message.seq >= 0) showPasses([], undefined);
    }
  }

  function connect() {
    ws = new WebSocket(`ws://${location.host}/ws`);
    ws.binaryType = "arraybuffer";
    ws.addEventListener("message", (e) => (typeof e.data === "string" ? onText(JSON.parse(e.data)) : onFrame(e.data)));
    ws.addEventListener("close", () => showError("passkit: error: the connection to passkit view closed (is the server still running?)", true));
  }

  window.addEventListener("resize", fit);
  fit();
  connect();
})();
