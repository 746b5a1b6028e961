"""``dome demo``: a whole simulated day at small scale, and its report."""
