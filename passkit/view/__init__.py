"""``passkit view``: an interactive viewer in the browser, rendered by passkit's headless context (``docs/view.md``).

* :mod:`passkit.view.messages`: what the page can change (profile, pipeline, AOV,
  camera and free-camera orbit, time, settings) and the validation of the
  page's messages;
* :mod:`passkit.view.worker`: the render thread, the one thread that owns the
  sessions and the GL context; it renders the latest request and drops stale ones;
* :mod:`passkit.view.server`: the local HTTP and WebSocket server (aiohttp) that
  serves the page (``static/``) and its frames;
* :mod:`passkit.view.command`: the command line.
"""
