"""Reference rendering with Mitsuba 3 and image metrics (imports mitsuba lazily)."""
