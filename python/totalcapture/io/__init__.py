"""Readers and writers of the file formats in data_schema/."""
