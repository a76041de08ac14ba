"""Output: images through OpenImageIO, written atomically (:mod:`.image`), and the writer thread (:mod:`.writer`)."""
