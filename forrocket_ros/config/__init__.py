"""
Configuration, validated once into frozen dataclasses.

``schema`` (the dataclasses), ``reading`` (validated reading and the shared checks), the
readers ``yaml_reader`` and ``forrocket_reader``, and ``loader`` (the dispatch by file type).
"""
