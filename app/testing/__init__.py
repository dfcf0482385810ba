"""Tools that tests, scripts and ``trisphere bench`` drive the lab with: a headless chromium's
settings, a websocket client that speaks viser's wire format, the lab bench.
The lab itself never imports them.
"""
