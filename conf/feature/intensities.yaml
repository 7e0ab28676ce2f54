# The preprocessed intensities themselves, no dimensionality reduction (seed §3.5.4).
name: intensities
