"""Terminal output shared by the command line and the library: consoles and progress
(:mod:`.console`), tables that fit the width (:mod:`.tables`), and text from outside made
printable on one line (:mod:`.untrusted`). rich imported lazily; numpy never."""
