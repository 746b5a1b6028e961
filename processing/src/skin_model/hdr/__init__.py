"""High-dynamic-range merging of raw exposure brackets."""

from .merge import merge_hdr

__all__ = ["merge_hdr"]
