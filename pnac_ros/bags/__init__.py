"""MCAP bags: writing, reading, metadata, audit, replay and relearn."""
