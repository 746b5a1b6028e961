"""Population statistics of face reflectance (Weyrich 2006, Sec. 7): tables, PCA ellipses, CCA."""
