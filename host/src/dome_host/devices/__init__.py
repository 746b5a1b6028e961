"""Device protocols and their drivers: one small protocol class per kind of device."""
