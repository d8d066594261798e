"""The typed configuration: scenarios (:mod:`.scenario`), loaded by :mod:`.load`."""
