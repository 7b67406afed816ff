"""Front ends: the command line, scenario files, output files and rerun recordings."""
