"""What masctl writes and reads: result tables, output folders, DataFrames, network exports
and the one run-folder store."""
