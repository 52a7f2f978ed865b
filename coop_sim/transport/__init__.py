"""Transport: the bus protocols, the Zenoh adapter (the only zenoh importer) and an in-memory bus."""
