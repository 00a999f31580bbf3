"""What the tool writes and prints: files written atomically, plots, tables, progress."""
