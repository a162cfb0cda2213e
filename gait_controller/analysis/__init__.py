"""Many-seed experiments and figures: :mod:`.reproduce`, :mod:`.sweep`, :mod:`.figures`."""
