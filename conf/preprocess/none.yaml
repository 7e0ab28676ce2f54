# No preprocessing: the spectra go on as read (e.g. already processed data sets such as RaMPP).
steps: []
