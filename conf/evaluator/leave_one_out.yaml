# Leave-one-out (seed §3.5.4): every spectrum classified by the pipeline refit on all the others.
name: leave_one_out
missing_class: error   # error | allow (a class absent from a fold's training spectra)
