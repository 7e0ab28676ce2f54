"""Feature extractors (registered ``feature`` components): PCA scores, plain intensities, PLS scores.

Seed §3.5.4: classifier inputs are principal component scores or the spectral intensities themselves.
"""
