"""packmotion co-simulation glue: golden model, bus backends, runners, jobs and the command line."""
