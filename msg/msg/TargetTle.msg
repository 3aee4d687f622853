# One target satellite as a two-line element set.
string id            # unique catalogue id (NORAD number as text, or any unique name)
string name
string line1
string line2
