"""What the gate lets through, in numbers: sizes, rates, timeouts and the texts and headers of
its answers. Each limit sits well above what a page of the lab ever sends and far below what
would hurt the lab (docs/security.md).
"""

from __future__ import annotations

MAX_MESSAGE_BYTES = 64 * 1024  # the page's largest message (a camera update) is ~300 B


# viser's page sends an uploaded file in parts of 512 KiB: one part is the largest frame.
UPLOAD_PART_BYTES = 512 * 1024


MAX_FRAME_BYTES = UPLOAD_PART_BYTES + 4096  # a part and its message around it


MAX_UPLOAD_BYTES = 1_000_000  # the gate's own ceiling; the lab's controls accept less or equal


UPLOADS_PER_MINUTE = 6  # per client, in a burst of UPLOAD_BURST


UPLOAD_BURST = 3.0


MAX_UPLOADS_IN_FLIGHT = 4  # over every client: each may hold up to a file in viser's memory


MAX_CONNECTIONS = 32


# A render of the page's view (the screenshot) arrives as one message: the largest frame
# bounds it. JPEG renders of a full-HD view are 100-300 kB.
MAX_RENDER_BYTES = UPLOAD_PART_BYTES


RENDER_TIMEOUT_S = 15.0


MAX_RENDERS_EXPECTED = 2


# Messages per second per client. A page sends at most ~20 slider values per second per
# control while dragging, and camera updates while the view moves; 200/s leaves room for both.
RATE_PER_S = 200.0


BURST = 400.0


# A new connection starts with a small part of the burst, so that reconnecting does not buy a
# client a fresh burst; every client together may send LAB_RATE_PER_S (32 busy pages' worth
# is far more than the lab needs).
FIRST_BURST = 50.0


LAB_RATE_PER_S = 1000.0


LAB_BURST = 2000.0


# A client that has this many messages dropped for its rate within one second is disconnected:
# it is not a page, and reading its flood would cost the lab CPU.
KICK_AFTER_DROPS = 2000


# Frames of any kind (pings and message fragments included, which never reach the message
# filter) one client may send per second before it is cut off.
MAX_FRAMES_PER_S = 3000


# Bytes one client may send per second (a page sends a few kB; three messages of the largest
# size fit), saved up to one upload's worth. A new connection starts with a second's worth:
# reconnecting buys no upload allowance. Checked before the bytes are parsed: parsing a flood
# of tiny frames is what costs.
MAX_BYTES_PER_S = 3 * MAX_MESSAGE_BYTES


BYTE_BURST = MAX_UPLOAD_BYTES + MAX_FRAME_BYTES


# permessage-deflate towards the page: every plot update resends its whole window (viser sends
# arrays uncompressed), so with a window large enough to hold one round of plot updates (32 kB,
# the largest deflate has) the previous round is found again and little more than the new rows
# travels. Level 1 costs a few percent of a core per tab; higher levels save a few percent.
DEFLATE_WINDOW_BITS = 15


DEFLATE_LEVEL = 1


# A client that has not sent its camera message (a page does at once) within this time, or
# whose connection has taken no data for STALLED_S, holds a connection slot for nothing.
HANDSHAKE_TIMEOUT_S = 10.0


STALLED_S = 30.0


WATCH_INTERVAL_S = 1.0


LOG_INTERVAL_S = 1.0


# Lines the gate may log per second over all clients (bursts of LOG_BURST).
LOG_LINES_PER_S = 5.0


LOG_BURST = 20.0


# New websockets per second over all clients: each one is sent the whole scene and GUI state,
# a page opens one when it loads, and a client that reconnects in a loop is refused (429).
CONNECT_RATE_PER_S = 20.0


CONNECT_BURST = 40.0


MAX_COUNTED_REASONS = 64


TOKEN_PARAM = "token"


LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})


FORBIDDEN_TEXT = (
    "403 Forbidden: this lab needs its access token. Open the URL that `trisphere serve` "
    "printed when it started (it ends in ?token=...).\n"
)


EMBED_PARAM = "embed"


EMBED_TICKET_S = 120.0  # a cell's frame loads within seconds of lab.show()


MAX_EMBED_TICKETS = 16


# The embedded page may be framed by pages of this machine's loopback origins on any port
# (Jupyter's, VS Code's), nothing else. CSP has no syntax for an IPv6 literal host.
EMBED_ANCESTORS = "'self' http://localhost:* http://127.0.0.1:*"


EMBED_TEXT = (
    "403 Forbidden: this embedded view's link was used already or has expired; run "
    "lab.show() again.\n"
)


SECURITY_HEADERS = {
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": "frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}
