"""The command line and the apps it runs (demo, study)."""
