"""Errors a user can act on. The CLI prints their message alone and exits 2."""


class SchoolError(Exception):
    """A problem with the user's input: config, run file or settings.

    The message names the file, the key and the allowed values, in the form
    ``FILE: key: problem (allowed: ...)``.
    """


class UnstableSettingError(SchoolError):
    """A setting (such as dt) that would make the integration unstable."""


class NonFiniteStateError(SchoolError):
    """The state of a fish became NaN or infinite."""

    def __init__(self, species: str, fish: int, time: float, what: str = "state"):
        self.species, self.fish, self.time = species, fish, time
        super().__init__(f"non-finite {what}: species {species!r}, fish {fish}, at t = {time:.6g} s")
