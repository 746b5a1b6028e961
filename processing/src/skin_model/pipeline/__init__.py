"""The processing stages driven by ``dome process``: HDR -> lumitexels -> albedo -> BRDF."""
