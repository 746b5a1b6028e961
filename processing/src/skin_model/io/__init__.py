"""Reading the session store and calibration files (documented formats, no daemon)."""
