"""Reading and writing files: log files and their units, atomic writes, interrupts."""
