"""Looking at results: comparing runs (``hrisim compare``), viewing them (``hrisim view``)."""
