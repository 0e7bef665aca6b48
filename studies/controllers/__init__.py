"""Control-law plugins for studies (``controller = "controllers.MODULE:ATTR"``)."""
