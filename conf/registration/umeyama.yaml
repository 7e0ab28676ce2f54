# Closed-form least-squares similarity (Umeyama 1991): rotation, translation and scale.
name: umeyama
