"""The driver HMI: scene messages, the web service (Zenoh -> WebSocket gateway, static page) and the replay of finished runs."""
