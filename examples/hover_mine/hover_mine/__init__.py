"""A controller of your own for hover_afsmc: a PID law per axis (docs/controllers.md)."""
