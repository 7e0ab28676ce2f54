# The seed's preprocessing chain (§3.5.3): median filter (5 points) -> Symlet wavelet denoising
# (MATLAB wden 'sqtwolog', soft, 'sln', level 5, sym8) -> adaptive minmax background subtraction
# (Cao et al. 2007) -> 0..1 min-max normalisation. Intensities in a.u., wavenumbers in cm^-1.
steps:
  - name: median_filter     # the steps' declared defaults are the seed's values (sensorbot-list preprocess)
  - name: wavelet_denoise
  - name: adaptive_minmax   # variant: plain (its default) or weighted; only the name here, so that a sweep
                            # preprocess.steps.2.name=asls,arpls,snip swaps in another baseline
  - name: normalize_minmax
