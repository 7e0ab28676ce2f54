# Standard normal variate only: centre each spectrum on its mean and divide by its standard deviation (a.u.).
# For spectra that arrive already background-corrected and scaled (e.g. RaMPP).
steps:
  - name: snv
