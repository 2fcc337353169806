"""The run's report: report.html and the sections the pipeline assembles for it."""
