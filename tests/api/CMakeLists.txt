# tests for api are added by their owners
