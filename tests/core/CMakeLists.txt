# tests for core are added by their owners
