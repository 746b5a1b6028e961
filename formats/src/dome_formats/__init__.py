"""The documents of the session store, declared once.

The host writes them, calibration writes its files, processing reads them;
none of those packages imports another to agree on a field.  This package
imports nothing of the project.
"""
