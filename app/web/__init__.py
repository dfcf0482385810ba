"""The page room: the gate every byte a page sends passes, addresses, the index page and
compact payloads."""
