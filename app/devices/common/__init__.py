"""What every device shares: the HTTP client, the event poster and spool, the server's clock."""
