# examples/: small programs that link tilewire as a user would.
