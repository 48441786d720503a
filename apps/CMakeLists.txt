# Command-line apps; each lands in build/bin.
