# Seed §3.5.3.1: median filter, wavelet denoising, 2-D morphological (circle closing) background,
# min-max normalisation.
steps:
  - name: median_filter
  - name: wavelet_denoise
  - name: morphological_2d
  - name: normalize_minmax
