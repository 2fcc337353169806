"""Foundation: errors, units, atomic file output, output directories, worker processes, compiled-kernel
support, the version. Imports nothing else of the explorer."""
