/* Host stand-in for semihost.c, so that the same test main runs natively (stdio is fine here:
 * this is test harness code, never part of the generated controller). */
#include <stdio.h>
#include <stdlib.h>

#include "semihost.h"

void semihost_write0(const char *text)
{
    (void)fputs(text, stdout);
}

void semihost_exit(int status)
{
    exit(status);
}
