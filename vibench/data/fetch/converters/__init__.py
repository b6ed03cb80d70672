"""Converters from a dataset's published format to the layout a vibench reader reads (readers
stay layout readers): ``vibench data convert``."""
