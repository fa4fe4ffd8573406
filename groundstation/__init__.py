"""The ground station: records, tunes and reports (figures)."""
