"""What both families share at run time: loading generated modules, compiling per-model templates,
result files and progress bars."""
