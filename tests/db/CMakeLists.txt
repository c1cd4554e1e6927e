# tests for db are added by their owners
