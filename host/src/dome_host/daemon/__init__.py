"""The acquisition daemon: capture jobs, rig providers, the HTTP/WebSocket API and its server."""
