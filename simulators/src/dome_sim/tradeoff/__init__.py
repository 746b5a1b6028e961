"""The trade study of time against accuracy (``dome bench tradeoff``, docs/accuracy-speed.md)."""
