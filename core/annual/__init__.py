"""Annual climate-based daylight: weather years, hourly skies, daylight coefficients, metrics."""
