"""Frame sources behind ``annotations.sequence.open_sequence``: DICOM files and folders,
image folders and videos, plus the display mapping they share."""
