"""The gate in front of viser: who may connect to the lab, and what a connected page may send.

viser 1.1.1 on its own serves any ``Host`` and any ``Origin``, accepts client messages of up
to 50 MB, writes every key of a GUI update onto the control's state (``update_cb``,
``sync_cb``, ...), applies updates from clients that never finished their handshake, and
broadcasts a new value to every tab before the application has seen it. A lab on 127.0.0.1 is
reachable from any web page its user visits (cross-site websockets, DNS rebinding), so every
byte a client sends passes through this module first:

* **Handshakes** (the page and its websocket): the ``Host`` must name the bound address, a
  loopback name or a name the user allowed (``--allow-host``), on any port, so that an SSH
  tunnel (``ssh -L 9000:localhost:8080`` sends ``Host: localhost:9000``) works while a rebound
  hostname is refused: the check is on the name, which is what DNS rebinding changes; an
  ``Origin``, when present, must be the origin the ``Host`` names (``http`` or ``https``), or
  an allowed name's; the run's token must be presented, in the URL (``?token=...``) or in the
  cookie set on the first authenticated visit (``HttpOnly``, ``SameSite=Strict``), as Jupyter
  does: a page asked for with the token in its URL is redirected to the same URL without it,
  with the cookie, so the token stays out of the address bar and the browser's history. Every
  response forbids framing, but for the one answer to an *embed ticket*
  (``Admission.embed_ticket``, what ``Lab.show()`` puts in a notebook cell's frame): single
  use, valid for :data:`EMBED_TICKET_S`, it lets the page be framed by loopback origins only
  (:data:`EMBED_HEADERS`) and hands the page's websocket the token in its URL (a notebook
  on another loopback name is another site, to which the ``SameSite=Strict`` cookie is not
  sent). At most ``max_connections`` websockets at once.
* **Messages**: at most :data:`MAX_MESSAGE_BYTES` each (a larger one closes the connection)
  and :data:`RATE_PER_S` per client (a client far above that is disconnected); only the
  message types the page sends, with the fields and types viser expects; GUI updates only as
  ``{"value": v}``, only after the client's handshake (its first camera message), only for
  enabled controls the lab offers, validated by the lab (``app.sim.controls``) and re-encoded with
  the validated value, so viser, and every other tab, only ever sees values the lab accepted.
* **Uploads** (viser's ``FileTransferStartUpload`` and ``FileTransferPart``): only to an
  upload button the lab offers and of a size it accepts (:mod:`.uploads`), one transfer
  per client at a time, :data:`UPLOADS_PER_MINUTE` per client, :data:`MAX_UPLOADS_IN_FLIGHT`
  over the lab; each part must belong to the client's transfer, be new and have exactly the
  size the declared file size implies, so the parts viser assembles are the file declared. A
  part is the only message larger than :data:`MAX_MESSAGE_BYTES` (up to
  :data:`MAX_FRAME_BYTES`); every client's bytes pass a token bucket of
  :data:`MAX_BYTES_PER_S` with room for one upload (:data:`BYTE_BURST`).
* **Commands and renders**: a hotkey or command palette entry (``CommandTriggerMessage``)
  only for a command the lab offers and has enabled; a render of the page's view
  (``GetRenderResponseMessage``, the screenshot) only when the lab has asked that client for
  one (:meth:`Gate.expect_render`), at most :data:`MAX_RENDER_BYTES`.
* **Scene gestures**: a click in the scene (``ScenePointerMessage``), a drag or click on a
  node (``SceneNodeDragMessage``, ``SceneNodeClickMessage``) and a transform gizmo's moves
  (``TransformControls*Message``) only with finite numbers of a sane size, and, but for the
  scene click, only for a node the lab offers that gesture on (``scene_validator``).
* **Log**: what is dropped is counted; at most one line per client per second says how many
  and why. Nothing a client sends can put a traceback in the log.

:func:`start_viser` installs the gate: viser builds its websocket server through
``websockets.asyncio.server.serve``, and for the duration of that call it is handed a
``serve`` with the gate's hooks (handshake checks, response headers, size limit and a
connection class that filters every message). This depends on viser's private server code,
which is why viser is pinned; :func:`start_viser` refuses to return a server the gate is not
in front of.
"""
