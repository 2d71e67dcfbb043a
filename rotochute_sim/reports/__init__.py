"""Reports a person reads in a browser: one self-contained HTML page per command and a story page linking them."""
