"""The lighting designer's deliverables: EN 12464-1 calculation areas, glare, the report."""
