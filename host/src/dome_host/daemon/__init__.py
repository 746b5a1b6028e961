"""The acquisition daemon: the HTTP/WebSocket API over one rig and store, and its server."""
