"""Face editing (Weyrich 2006, Sec. 8): texture, colour and BRDF transfer by histograms."""
